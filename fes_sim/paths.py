"""Where the project's shipped files are, in a source checkout or an installed package."""

from pathlib import Path


def config_dir() -> Path:
    """The shipped config/ directory (scenarios, muscle paths, DDS profile).

    A source checkout (or editable install) has it beside the package; an
    installed package has it under share/fes_sim/config of its ament prefix.
    """
    source = Path(__file__).resolve().parent.parent / 'config'
    if source.is_dir():
        return source
    try:
        from ament_index_python.packages import get_package_share_directory
        return Path(get_package_share_directory('fes_sim')) / 'config'
    except (ImportError, LookupError, ValueError):
        return source
