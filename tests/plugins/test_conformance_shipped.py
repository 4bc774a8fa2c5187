"""Every shipped component passes the conformance kit (as third-party ones should)."""

from hristudy.core.registry import load_plugins
from hristudy.core.testing import parametrize_with_checks

_SHIPPED = load_plugins(autoload=False)
CLASSES = [
    cls
    for kind in ("simulator", "estimator", "predictor", "planner")
    for _, cls in _SHIPPED.registry.items(kind)
]


@parametrize_with_checks(CLASSES, registry=_SHIPPED.registry)
def test_shipped_component_conforms(check):
    check()


# the MPC's "safe" preset (yield layer) is a different control path: it conforms too
_MPC = _SHIPPED.registry.get("planner", "mpc")


@parametrize_with_checks([(_MPC, {"preset": "safe"})], registry=_SHIPPED.registry)
def test_safe_mpc_preset_conforms(check):
    check()
