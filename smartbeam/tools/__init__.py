"""Host-side tools: build the FMUs, co-simulate them (FMPy, libcosim, SSP,
container), report, regress, and the command line."""
