"""The FMU runtime core: everything an FMU bundles, and nothing else.

numpy and the standard library only (pythonfmu for the slave classes): no
scipy, no python-control. scipy and python-control on an FMU's runtime path
make non-Python FMI hosts crash at process exit. The build copies this
package into each FMU under a name of its own (see
:mod:`smartbeam.export.pythonfmus`); within it, imports are relative.

* :mod:`.config`, :mod:`.bounds` -- validated configuration and its bounds
* :mod:`.interface` -- the one description of both FMUs' variables
* :mod:`.fem`, :mod:`.model` -- finite elements, state space, modal form
* :mod:`.zoh`, :mod:`.plant` -- exact closed-form stepping of the modes
* :mod:`.laws` -- the controller's run-time step
* :mod:`.slave`, :mod:`.beam`, :mod:`.controller`, :mod:`.source` -- the FMU slaves
"""
