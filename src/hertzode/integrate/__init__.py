"""The integrators: they take a :class:`hertzode.model.System` and return a raw run.

:mod:`~hertzode.integrate.events` scans steps for contact events and locates them;
:mod:`~hertzode.integrate.reference` drives CVODE (backends in
:mod:`hertzode.integrate.cvode`) through :mod:`~hertzode.integrate.driver` or
:mod:`~hertzode.integrate.clusters_run`, which share :mod:`~hertzode.integrate.records`
and :mod:`~hertzode.integrate.tolerances`; :mod:`~hertzode.integrate.verlet` is the
paper's fixed-step velocity Verlet (compiled steps in
:mod:`~hertzode.integrate.verlet_kernel`, events by :mod:`~hertzode.integrate.step_events`).
"""
