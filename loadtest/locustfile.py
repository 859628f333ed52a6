"""Locust users that play like ``worldgen loadtest`` players (locust is not a dependency).

    pip install locust
    locust -f loadtest/locustfile.py --host http://127.0.0.1:8000

Each user walks with momentum (``worldgen.tools.loadtest.Player``) and fetches the chunks that enter
its view: GLB for every chunk in view, voxels near it, with ``If-None-Match`` for chunks it
fetched before (a 304 counts as a success).
"""

from __future__ import annotations

import itertools

from locust import HttpUser, between, task

from worldgen.tools.loadtest import STEP_SECONDS, LoadTest, Player

_players = itertools.count()
"""Gives each user its own seeded walk."""


class ChunkPlayer(HttpUser):
    """One game client."""

    wait_time = between(STEP_SECONDS, STEP_SECONDS)

    def on_start(self) -> None:
        test = LoadTest(str(self.host), players=1, duration_seconds=1)
        self.player = Player(test, next(_players))
        self.column: tuple[int, int] | None = None

    @task
    def walk(self) -> None:
        if self.player.column() != self.column:
            self.column = self.player.column()
            view = self.player.view()
            entering = [path for path in view if path not in self.player.in_view]
            self.player.in_view = set(view)
            for path in entering:
                self.fetch(path)
        self.player.step()

    def fetch(self, path: str) -> None:
        headers = {}
        if path in self.player.etags:
            headers["If-None-Match"] = self.player.etags[path]
        name = "/v1/worlds/[seed]/chunks/[x]/[y]/[z]." + path.rsplit(".", 1)[1].split("?")[0]
        with self.client.get(path, headers=headers, name=name, catch_response=True) as response:
            if response.status_code == 200:
                self.player.etags[path] = response.headers.get("ETag", "")
                response.success()
            elif response.status_code == 304:
                response.success()
            else:
                response.failure(f"status {response.status_code}")
