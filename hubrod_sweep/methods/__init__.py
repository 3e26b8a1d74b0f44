"""The time integration methods behind one interface, and one case of any scene.

Each method is a module named by its record in ``registry`` and gives:

- ``simulate(scene, inputs, with_modal=False, full_state=False, model=None) -> dict``:
  one case from rest, its outputs as plain arrays keyed by name (``scenes.outputs``);
- ``check_step(scene, inputs, model=None)``: raise ``StabilityError`` if the case's step
  is beyond the method's limit (a no-op for a method any step of which is stable);
- ``run_batch(cases, fields)`` if its record says ``batch`` (in the record's
  ``batch_module`` if it names one): a chunk of cases in one call;
- ``steps_clear(scene, cases)`` optionally: for columns of case inputs, where the step
  surely passes ``check_step``, by bounds for all the cases at once (a grid's checks run
  ``check_step`` only on the others, ``plan.checks``);
- ``ladder(scene, inputs, models)`` optionally: tolerance mode's fast runs of one case
  (``tolerance/runs.py`` uses ``simulate`` without it).

:func:`case.simulate` and :func:`case.check_step` pick the method from
``inputs['integrator']``. This package's ``__init__`` imports nothing, so that the study
vocabulary can read the records of ``registry`` without loading any method.
"""
