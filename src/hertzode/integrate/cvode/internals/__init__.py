"""What the direct backend's fused fixed-point iteration reads and writes of SUNDIALS'
private memory.

SUNDIALS' public API gives no way to run CVODE's fixed-point iteration in fewer passes
than SUNNonlinSol_FixedPoint's; these modules do it from outside: the places of a few
fields of CVODE's and the fixed-point solver's memory are found by search
(:mod:`~hertzode.integrate.cvode.internals.layout`), and the solver's solve operation
is pointed at compiled code (:mod:`~hertzode.integrate.cvode.internals.fixed_point`).
It is checked against SUNDIALS itself before it is used
(:func:`hertzode.integrate.cvode.checks.fused_fixed_point_ok`), and only on the SUNDIALS
builds it was tested on (:func:`hertzode.integrate.cvode.sundials.tested_build`).  The
other fast paths go through hertzode's own N_Vector
(:mod:`hertzode.integrate.cvode.nvector`): nothing outside this package touches
SUNDIALS' memory but through its public functions and the structs its headers publish
for users to fill.
"""
