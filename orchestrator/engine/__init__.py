"""The co-simulation engine: system model, SSP, static checks, FMU handles, master, recorders.

It runs any FMI 2.0 system and knows nothing of quadrotors, studies or the command line."""
