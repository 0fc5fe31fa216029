"""The FMI importers other than this project's master: the Open Simulation Platform's libcosim
(libcosimpy) and ecos (ecospy), both driven by :mod:`.osp`."""
