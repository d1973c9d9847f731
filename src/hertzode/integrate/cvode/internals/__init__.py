"""What the direct backend's fast paths read and write of SUNDIALS' private memory.

SUNDIALS' public API gives no way to hand CVODE a prediction, a Nordsieck correction or a
fixed-point solve of one's own for a serial vector; these modules do it from outside:
the place of CVODE's Nordsieck array and of a few fields of CVODE's and the fixed-point
solver's memory are found by search (:mod:`~hertzode.integrate.cvode.internals.layout`),
and entries of the vectors' and the solver's operations tables are pointed at compiled
code (:mod:`~hertzode.integrate.cvode.internals.prediction`,
:mod:`~hertzode.integrate.cvode.internals.fixed_point`).  Each is checked against
SUNDIALS itself before it is used (:mod:`hertzode.integrate.cvode.checks`).  Nothing
outside this package touches SUNDIALS' memory but through its public functions.
"""
