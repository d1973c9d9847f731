"""CVODE backends of the reference driver: the direct stepper (one CVODE for the chain,
compiled fast paths), the clusters engine (one CVODE per cluster of grains in contact)
and the Nordsieck-history kernels they share."""
