"""The recorder's file: open it with the run stored in it, store the count check, close it.

The recorder node (:mod:`fes_sim.ros.nodes.recorder`) opens its MCAP file
with :func:`open_recording` (the scenario and the run's nodes attached, by
:func:`fes_sim.recording.provenance.attach_run`), writes the messages it
receives, stores the end-of-run message-count check with
:func:`store_count_check` and finalises the file with :func:`close_recording`.
"""

from pathlib import Path
from typing import Mapping, Optional, Sequence

from fes_sim.recording.provenance import (attach_run, count_check, COUNTS_METADATA, counts_record,
                                          describe_check)
from fes_sim.recording.writer import McapWriter

COMPRESSIONS = ('zstd', 'lz4', 'none')


def open_recording(output: str, compression: str, chunk_size: int, flush_interval_s: float,
                   scenario_spec: str, scenario_name: str, scenario_description: str,
                   run_nodes: str, file_process: bool = False) -> McapWriter:
    """Open the run's MCAP file at ``output``, the scenario and the run's nodes stored in it.

    compression: one of COMPRESSIONS; chunk_size: bytes; flush_interval_s: a
    chunk closes once it spans this much simulated time (s); scenario_spec:
    the ``scenario`` parameter (a file path or the YAML text), scenario_name
    and scenario_description: the loaded scenario's; run_nodes: the run's
    nodes (JSON, '' when unknown); file_process: the records and the file in a
    process of the writer's own (:mod:`fes_sim.recording.file_process`), not
    only a thread. ValueError naming the parameter for a bad compression or a
    directory that does not exist.
    """
    if compression not in COMPRESSIONS:
        raise ValueError(f'recorder parameter compression: {compression!r} is not one of '
                         f'{list(COMPRESSIONS)}')
    path = Path(output)
    if path.parent and not path.parent.is_dir():
        raise ValueError(f'recorder: directory of {output!r} does not exist')
    # Encoding, compression and file writes in a thread of the writer's own (or a
    # process): off the path of the recorder's callbacks, which the lockstep waits for.
    writer = McapWriter(path, compression=compression, chunk_size=chunk_size,
                        flush_interval_ms=flush_interval_s * 1e3,
                        background='process' if file_process else True)
    try:
        attach_run(writer, scenario_spec, scenario_name, scenario_description, run_nodes)
    except BaseException:
        writer.close()
        raise
    return writer


def store_count_check(writer: McapWriter, reports: Mapping[str, Mapping[str, int]],
                      reporters: Sequence[str], senders: Mapping[str, Sequence[str]]
                      ) -> tuple[dict, list[str]]:
    """Compare the file's counts with the reported ones; store the check (if still open).

    reports: node -> {topic: messages it published} (its DONE report);
    reporters: the nodes that should have reported; senders: topic -> the
    senders seen on it. Returns the check
    (:func:`fes_sim.recording.provenance.count_check`) and one line per problem.
    """
    check = count_check(writer.counts, reports, {t: sorted(s) for t, s in senders.items()},
                        list(reporters))
    if not writer.closed:
        writer.add_metadata(COUNTS_METADATA, counts_record(check))
    return check, describe_check(check)


def close_recording(writer: McapWriter, bag_metadata: bool, check: Optional[dict]) -> str:
    """Finalise ``writer``'s file, and metadata.yaml beside it if ``bag_metadata``.

    Returns the line to log (with the status of ``check``, the count check if
    one was made), '' if the file was closed already.
    """
    if writer.closed:
        return ''
    writer.close()
    if bag_metadata:
        writer.write_bag_metadata_yaml()
    status = f'; counts {check["status"]}' if check else ''
    return f'wrote {writer.message_count} messages to {writer.path}{status}'
