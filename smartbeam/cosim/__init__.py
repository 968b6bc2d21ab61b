"""Running FMUs: the FMPy co-simulation master, the other engines (FMPy's SSP
runner, libcosim, the container FMU) and the environment a non-Python host
needs for pythonfmu FMUs."""
