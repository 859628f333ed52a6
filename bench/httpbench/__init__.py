"""Requests/s and latency of the HTTP service on loopback, next to the ceiling of its stack.

Run from the repository root: ``python -m bench.httpbench`` (``--help`` lists the options;
``--duration 1 --repeats 1`` is a quick check that everything still runs).

One run measures, with the same load generator, the same uvicorn settings and the same bytes:

- **hits**, **304** and **cold** generation against ``worldgen``'s app
  (:mod:`bench.httpbench.scenarios` says what is requested);
- **bare**: a bare Starlette endpoint under the same uvicorn command line that returns the
  same bytes and headers from a dict and answers the same 304s (:mod:`bench.httpbench.bare`):
  the ceiling of this stack;
- **in-process**: the ``ChunkService`` facade itself (:mod:`bench.httpbench.facade`) over
  ``TieredStore(memory=MemoryStore())``, and a second row with the disk tier the server also
  writes to: the ceiling of cold generation.

Every request says ``Accept-Encoding: identity``: both sides store and send the same GLB bytes.
The load generator is ``wrk`` when it is on ``PATH`` (``--load-generator`` overrides,
:mod:`bench.httpbench.wrk`), else the asyncio client (:mod:`bench.httpbench.client`). Each
figure is the median of ``--repeats`` runs of ``--duration`` seconds, each after its own
one-second warm-up run (:mod:`bench.httpbench.runs`). The "server CPU" column is the CPU time
the server's process tree (or the in-process facade) spent per request in the measured window:
it does not depend on whether the load generator kept up. :mod:`bench.httpbench.report` prints
the machine, the versions and the table.

Targets (issue 6): hits at least 70 % of the bare endpoint's requests/s, 304s at least 80 %,
cold generation at least 85 % of the in-process facade's chunks/s on the same cores.
"""
