"""The particle-filter family: ``pf-seed`` (the assignment's filter), ``pf`` (SIR), ``amcl`` and the resampling schemes."""
