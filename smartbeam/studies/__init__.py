"""Studies over the FMUs: the reference report, the regression of FMU outputs
against committed references, and design sweeps."""
