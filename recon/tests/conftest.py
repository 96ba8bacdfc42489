import shutil
from pathlib import Path

import pytest

from drone_sfm.progress import Progress
from drone_sfm.synthetic import SurveySpec, make_survey


class Recorder(Progress):
    """Progress that keeps the events (tests assert on warnings)."""

    def __init__(self):
        super().__init__("json")
        self.events = []

    def _emit(self, event):
        self.events.append(event)

    def warnings(self):
        return [e["message"] for e in self.events if e["event"] == "log" and e["level"] == "warn"]


@pytest.fixture
def progress():
    return Recorder()


@pytest.fixture(scope="session")
def survey(tmp_path_factory) -> tuple[Path, dict]:
    """A 16-image synthetic survey with GPS and known poses (rendered once per session)."""
    out = tmp_path_factory.mktemp("survey")
    gt = make_survey(out, SurveySpec())
    return out / "images", gt


@pytest.fixture(scope="session")
def survey_no_gps(tmp_path_factory) -> tuple[Path, dict]:
    out = tmp_path_factory.mktemp("survey_nogps")
    gt = make_survey(out, SurveySpec(gps=False, rows=4, cols=3, seed=2))
    return out / "images", gt


def copy_images(src: Path, dst: Path, names=None) -> Path:
    dst.mkdir(parents=True, exist_ok=True)
    for p in sorted(src.iterdir()):
        if names is None or p.name in names:
            shutil.copy(p, dst / p.name)
    return dst
