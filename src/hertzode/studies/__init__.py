"""What is done with results: analysis, verification against the reference, audits of
archives, the paper's study, parameter sweeps and figures."""
