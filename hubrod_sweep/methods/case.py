"""One case of any scene, by the method its inputs name (the interface of ``methods``)."""

from __future__ import annotations

from collections.abc import Mapping

from hubrod_sweep.methods import registry
from hubrod_sweep.model import rod
from hubrod_sweep.scenes import SCENES, modes


def method_of(inputs: Mapping) -> registry.Method:
    """The record of the case's method."""
    return registry.get(str(inputs.get("integrator") or registry.DEFAULT))


def simulate(
    scene: str,
    inputs: Mapping,
    with_modal: bool = False,
    full_state: bool = False,
    model: rod.RodModel | None = None,
) -> dict:
    """Run one case of ``scene`` (prescribed, torque or modes) with fixed N and dt.

    ``inputs`` by bare name (``plan.grid.Grid.case_inputs``); ``with_modal`` / ``full_state``
    also return the modal coordinates c, e (n_save, N) / the whole state; ``model`` replaces
    the rod ``inputs`` describe. Outputs: ``stepped.simulate_prescribed`` and
    ``stepped.simulate_torque``, ``scenes.modes.simulate``.
    """
    if not SCENES[scene].time_stepped:
        return modes.simulate(inputs, with_modal, full_state, model)
    code = method_of(inputs).code()
    return code.simulate(scene, inputs, with_modal=with_modal, full_state=full_state, model=model)


def check_step(scene: str, inputs: Mapping, model: rod.RodModel | None = None) -> None:
    """Check a case's time step against its method's limit before it runs.

    Not in tolerance mode, whose steps are chosen per case. Raises ``StabilityError``.
    """
    if not SCENES[scene].time_stepped or inputs.get("target_error") is not None:
        return
    method = method_of(inputs)
    if method.step_limit:
        method.code().check_step(scene, inputs, model)
