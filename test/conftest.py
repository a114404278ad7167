"""Shared fixtures. Every DDS participant in the tests stays on loopback.

Tests that need Pinocchio (and example-robot-data for the UR5) carry the ``pinocchio`` marker
(whole modules: PINOCCHIO_MODULES). They are deselected only when NURBS_NO_PINOCCHIO=1, which
only the numpy-1.26 CI leg sets (PyPI's Pinocchio needs numpy >= 2.2); everywhere else a
missing Pinocchio fails them (no skip).
"""
import json
import os
from pathlib import Path

import pytest

from nurbs_interp_ros.ros.transport.testing import apply_loopback_env  # noqa: E402

apply_loopback_env()      # forced, not defaulted: no test may put DDS traffic off loopback

DATA = Path(__file__).resolve().parents[1] / "nurbs_interp_ros" / "data"

# Property tests draw the same examples on every run (CI and a user's run agree; a failure is
# reproducible by rerunning); HYPOTHESIS_PROFILE=explore draws new ones each run.
from hypothesis import settings as _hyp_settings  # noqa: E402

_hyp_settings.register_profile("deterministic", derandomize=True)
_hyp_settings.register_profile("explore", derandomize=False)
_hyp_settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "deterministic"))

NO_PINOCCHIO = os.environ.get("NURBS_NO_PINOCCHIO", "") == "1"
# modules that import Pinocchio (through nurbs_interp_ros.robot) at module level
PINOCCHIO_MODULES = ("test_robot_kinematics.py", "test_robot_plan.py", "test_robot_sim.py",
                     "test_robot_xb7.py", "test_robot_stream_ik.py", "test_stream_job.py",
                     "test_node_errors.py", "test_robot_job.py", "test_stream_override.py",
                     "test_stream_hold.py", "test_stream_bridge.py", "test_feed_control.py")
collect_ignore = list(PINOCCHIO_MODULES) if NO_PINOCCHIO else []


def pytest_configure(config):
    config.addinivalue_line(
        "markers", "pinocchio: needs Pinocchio >= 3 (and example-robot-data for the UR5); "
        "deselected only with NURBS_NO_PINOCCHIO=1")


def pytest_collection_modifyitems(config, items):
    marker = pytest.mark.pinocchio
    for item in items:
        if item.path.name in PINOCCHIO_MODULES:
            item.add_marker(marker)
    if NO_PINOCCHIO:
        keep = [i for i in items if i.get_closest_marker("pinocchio") is None]
        dropped = [i for i in items if i.get_closest_marker("pinocchio") is not None]
        if dropped:
            config.hook.pytest_deselected(items=dropped)
            items[:] = keep


class RecordingLog:
    """A node logger's warning/error, kept as (level, text) in ``lines``."""

    def __init__(self):
        self.lines = []

    def warning(self, text):
        self.lines.append(("warning", text))

    def error(self, text):
        self.lines.append(("error", text))


def butterfly_chain(copies, **kw):
    """Chained butterflies (core.long_curves) from the package's butterfly document (a dict)."""
    from nurbs_interp_ros.core.long_curves import butterfly_chain as chain
    return chain(json.loads((DATA / "butterfly.json").read_text()), copies, **kw)


@pytest.fixture(scope="session")
def butterfly_path():
    return DATA / "butterfly.json"


@pytest.fixture(scope="session")
def butterfly_reference():
    return json.loads((DATA / "butterfly.reference.json").read_text())


@pytest.fixture(scope="session")
def butterfly_doc(butterfly_path):
    from nurbs_interp_ros.config import load_document
    return load_document(butterfly_path)


@pytest.fixture(scope="session")
def butterfly_curve(butterfly_doc):
    from nurbs_interp_ros.core.plan import curve_from_document
    return curve_from_document(butterfly_doc)


@pytest.fixture(scope="session")
def corrected_plan(butterfly_doc):
    from nurbs_interp_ros.core.plan import PlannerConfig, plan_curve
    return plan_curve(butterfly_doc, PlannerConfig(method="corrected"))


# Robot profiles: the XB7 (config/robot.yaml, the default) and the UR5 (config/robot_ur5.yaml).
CONFIG = Path(__file__).resolve().parents[1] / "config"
ROBOT_PROFILE_FILES = {"xb7": CONFIG / "robot.yaml", "ur5": CONFIG / "robot_ur5.yaml"}


def robot_profile(name):
    """RobotConfig of one profile, read from its params file."""
    from nurbs_interp_ros.robot.config import load_robot_config
    return load_robot_config(ROBOT_PROFILE_FILES[name])


@pytest.fixture(scope="module", params=sorted(ROBOT_PROFILE_FILES, reverse=True))
def robot_name(request):
    """Each robot profile in turn ("xb7", "ur5") for the robot-generic tests."""
    return request.param


@pytest.fixture(scope="module")
def robot_cfg(robot_name):
    return robot_profile(robot_name)


@pytest.fixture(scope="module")
def robot(robot_cfg):
    """The profile's RobotModel (Pinocchio, imported only when a test asks for it)."""
    from nurbs_interp_ros.robot.model import RobotModel
    return RobotModel(robot_cfg.model)


@pytest.fixture(scope="module")
def sim(robot_cfg, robot):
    """A DriveSim of the profile on that model."""
    from nurbs_interp_ros.robot.sim import DriveSim
    return DriveSim(robot_cfg, robot=robot)


@pytest.fixture(autouse=True)
def _embedded_signal_handlers_removed():
    """rclpy.try_shutdown leaves rclpy's SIGINT/SIGTERM handlers installed (rclpy does too):
    put the test process's own back after each test, so that SIGTERM still ends pytest."""
    yield
    import sys
    signals = sys.modules.get("nurbs_interp_ros.ros.transport.embedded.signals")
    if signals is not None:
        signals.uninstall_signal_handlers()
