"""Host-side modelling and design: state-space objects, model reduction, the
compensator design and the monolithic reference simulation (scipy and
python-control). Nothing here runs inside an FMU."""
