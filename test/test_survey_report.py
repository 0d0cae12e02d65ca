"""The survey report files from a hand-made run: figures written, numbers as derived here."""

import json

import numpy as np
import pytest

from swerve_icr_ros.analysis.survey_report import write_survey_report
from swerve_icr_ros.survey.verifier import verify_survey

V = 0.0508
FOOTPRINT = (0.3, -0.5, 0.4, 0.5)
NAMES = ('front_left', 'rear_left', 'rear_right', 'front_right')
WHEELS = np.array([[0.2, 0.2], [-0.2, 0.2], [-0.2, -0.2], [0.2, -0.2]])


def test_report_files_carry_coverage_violations_time_and_efficiency(tmp_path):
    """
    One lane over a 1 m x 0.9 m area, then a sideways step onto its unswept 0.1 m strip.

    Efficiency = 0.9 m^2 / (1 m x V) / total time, the time being 1.17 m / V + 0.35 m /
    0.1 m/s.
    """
    lane = np.linspace(-0.45, 0.72, 2341)
    step = np.linspace(0.0, 0.35, 351)[1:]
    t = np.concatenate([(lane + 0.45) / V, 1.17 / V + step / 0.1])
    poses = np.column_stack([np.concatenate([lane, np.full_like(step, 0.72)]),
                             np.concatenate([np.zeros_like(lane), step]),
                             np.zeros(len(t))])
    area = (0.0, -0.3, 1.0, 0.6)
    report = verify_survey(t, poses, FOOTPRINT, WHEELS, 0.02, area, V, NAMES, cell_size=0.01)
    summary = write_survey_report(tmp_path, t, poses, report, FOOTPRINT, WHEELS, NAMES, 1.0,
                                  notes=['segment return 1 aborted at 26.5 s'])
    for name in ('coverage.png', 'speed.png'):
        assert (tmp_path / name).read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    written = json.loads((tmp_path / 'report.json').read_text())
    assert written == json.loads(json.dumps(summary))
    total = 1.17 / V + 0.35 / 0.1
    assert written['total_time'] == pytest.approx(total)
    assert written['efficiency'] == pytest.approx(0.9 / (1.0 * V) / total)
    assert written['coverage'] == pytest.approx(0.8 / 0.9)
    assert written['violation_count'] == 2
    markdown = (tmp_path / 'report.md').read_text()
    assert '| wheel violations | 2 ' in markdown and 'front_left' in markdown
    assert f'{100 * 0.8 / 0.9:.3f} %' in markdown
    assert '- segment return 1 aborted at 26.5 s' in markdown
    assert written['notes'] == ['segment return 1 aborted at 26.5 s']
