"""``fes-sim validate``: every figure has a verdict, and --strict fails on a miss."""

import pytest

from fes_sim import cli
from fes_sim.cli import validation
from fes_sim.cli.validation import around, Check


def test_a_value_at_the_band_ends_is_within_and_beyond_them_outside():
    band = ((20.0, 60.0),)
    assert Check('torque', (20.0,), band, 'N m', '20-60 N m').verdict == 'within'
    assert Check('torque', (60.0,), band, 'N m', '20-60 N m').within
    assert Check('torque', (10.5,), band, 'N m', '20-60 N m').verdict == 'OUTSIDE'


def test_one_value_outside_its_band_makes_the_check_a_miss():
    bands = around((1.0, 2.0), 0.1)
    assert [x for band in bands for x in band] == pytest.approx([0.9, 1.1, 1.8, 2.2])
    assert Check('periods', (1.05, 2.1), bands, 's', '').within
    assert not Check('periods', (1.05, 2.3), bands, 's', '').within


def test_the_table_gives_a_verdict_column():
    table = validation.format_table([
        Check('isometric knee torque', (10.5,), ((20.0, 60.0),), 'N m', '20-60 N m', 1),
        Check('fusion frequency', (25.0,), ((20.0, 30.0),), 'Hz', '20-30 Hz', 1)])
    header, torque, fusion = table.splitlines()
    assert header.split()[-1] == 'verdict'
    assert '10.5 N m' in torque and torque.endswith('OUTSIDE')
    assert '25.0 Hz' in fusion and fusion.endswith('within')


@pytest.fixture(scope='module')
def shipped_checks(validation_checks):
    return validation_checks


@pytest.mark.parametrize('strict, code', [(False, 0), (True, 1)])
def test_validate_reports_misses_and_strict_exits_1(shipped_checks, monkeypatch, capsys,
                                                    strict, code):
    # The shipped model misses the isometric torque band (10.5 N m against
    # 20-60 N m, docs/validation.md), so --strict fails.
    assert not next(c for c in shipped_checks if c.name.startswith('isometric')).within
    monkeypatch.setattr(validation, 'checks', lambda: shipped_checks)
    assert cli.main(['validate', *(['--strict'] if strict else [])]) == code
    out = capsys.readouterr().out
    torque = next(line for line in out.splitlines() if line.startswith('isometric'))
    assert '10.5 N m' in torque and torque.endswith('OUTSIDE')
    assert out.rstrip().endswith('outside')


def test_the_fatigue_rows_give_every_family_within_bickel_2004(shipped_checks):
    """With fatigue, each family declines 44-67 % over Bickel's 180 trains; without, < 2 %."""
    from fes_sim.muscle.models import FAMILY_NAMES
    rows = {c.name: c for c in shipped_checks if 'Bickel 2004' in c.name}
    assert set(rows) == {f'{kind} ({family}): Bickel 2004 decline' for family in FAMILY_NAMES
                         for kind in ('fatigue', 'no fatigue')}
    for family in FAMILY_NAMES:
        on = rows[f'fatigue ({family}): Bickel 2004 decline']
        off = rows[f'no fatigue ({family}): Bickel 2004 decline']
        assert on.bands == ((44.0, 67.0),) and on.unit == '%' and on.within, on
        assert off.within and abs(off.values[0]) < 2.0, off
        assert '-0.00' not in off.shown()
    table = validation.format_table(list(rows.values()))
    assert '44-67 % (Bickel 2004)' in table


def test_the_gait2392_rows_compare_four_muscles_and_the_knee_ones_are_within(shipped_checks):
    """Moment arms against the source model's own curves: knee muscles equal, ankle ones near.

    On the source's leg lengths the knee muscles use gait2392's kinematics, so
    their largest difference is numerical (< 0.01 mm); the ankle muscles turn
    about Human 36's ankle axis instead of gait2392's oblique one, which
    shifts their arms by a few mm (2.77 mm gastrocnemius, 4.25 mm tibialis
    anterior: outside the 5 % band, docs/validation.md).
    """
    rows = {c.name.split(': ')[1].split(' moment arm')[0]: c for c in shipped_checks
            if 'vs gait2392' in c.name}
    assert set(rows) == {'vasti knee', 'hamstrings knee', 'gastrocnemius ankle',
                         'tibialis anterior ankle'}
    for name in ('vasti knee', 'hamstrings knee'):
        assert rows[name].within and rows[name].bands == ((0.0, 0.01),), rows[name]
        assert rows[name].values[0] < 1e-4
    for name in ('gastrocnemius ankle', 'tibialis anterior ankle'):
        low, high = rows[name].bands[0]
        assert low == 0.0 and 2.0 < high < 2.5
        assert 1.0 < rows[name].values[0] < 6.0, rows[name]
    assert '(gait2392, Delp 1990)' in validation.format_table(list(rows.values()))
