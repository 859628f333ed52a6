"""The tools on top of the service layer: the ``worldgen`` command and what it runs.

- :mod:`worldgen.tools.cli`: the ``worldgen`` command (``chunk | pregen | map | loadtest |
  warmup``; ``serve`` comes from the HTTP service, see :mod:`app.serve`).
- :mod:`worldgen.tools.pregen`: pre-generation of a region into a store.
- :mod:`worldgen.tools.loadtest`: simulated players against a running server.
- :mod:`worldgen.tools.client`: a small HTTP client of the service.
- :mod:`worldgen.tools.servers`: server processes on loopback (tests, benchmarks, ``make fleet``).
"""
