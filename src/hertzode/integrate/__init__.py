"""The integrators: they take a :class:`hertzode.model.System` and return a raw run.

:mod:`~hertzode.integrate.events` scans steps for contact events and locates them;
:mod:`~hertzode.integrate.reference` drives CVODE (backends in
:mod:`hertzode.integrate.cvode`); :mod:`~hertzode.integrate.verlet` is the paper's
fixed-step velocity Verlet.
"""
