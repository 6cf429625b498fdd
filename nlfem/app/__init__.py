"""The application layer: scene files, studies, the ``nlfem`` command line, mesh
generators and mesh/result files.  It only calls the library (core, interface, solve)."""

__all__: list[str] = []
