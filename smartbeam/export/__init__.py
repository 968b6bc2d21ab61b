"""Building FMUs: the pythonfmu FMUs and their build records, the standalone C
FMUs and their sources, the closed-loop SSP and container FMU, and matching
built FMUs to a configuration."""
