"""The reference world's team memory (beyond the paper; docs/environment.md, "Observations"), in plain Python
like the rest of env/reference.py, whose :class:`~pursuit_marl.env.reference.ReferenceWorld` is its only user:
where the team last saw each prey and when it last saw each cell, and the features a predator reads from them
(``obs_team_sightings``, ``obs_team_coverage``). Kept apart so that the rule book's file stays about the rules.
"""

from __future__ import annotations

from .config import COVERAGE_BLOCKS, COVERAGE_HORIZON

Cell = tuple[int, int]


class TeamMemory:
    """Mixed into ReferenceWorld, whose state it reads: ``predator_pos``, ``prey_pos``, ``prey_alive``, ``size``,
    ``H``, ``W``, ``N``, ``M``, ``cfg``, ``step_count``, and the memory ``sightings`` (per prey: (cell, age) or
    None) and ``cell_seen_at`` (cell -> the step the team last saw it)."""

    def sees(self, i: int, cell: Cell) -> bool:
        """Whether predator i sees ``cell``: the Euclidean distance from its body's centre to the cell's centre is
        at most the view radius (in half cells, to stay in integers)."""
        r, c = self.predator_pos[i]
        dr2 = 2 * cell[0] - (2 * r + self.size - 1)
        dc2 = 2 * cell[1] - (2 * c + self.size - 1)
        radius = self.cfg.predator_view_radius
        return dr2 * dr2 + dc2 * dc2 <= 4 * radius * radius

    def _sight(self, elapsed: int) -> None:
        """Fold this state's sightings into the team's memory: a prey some predator sees is remembered where it
        is, 0 steps ago; the others' sightings grow ``elapsed`` steps older; a prey out of the game is forgotten.
        Each memory is kept only where a feature reads it: neither is part of the state the rules play on."""
        if self.cfg.obs_team_coverage:
            for r in range(self.H):
                for c in range(self.W):
                    if any(self.sees(i, (r, c)) for i in range(self.N)):
                        self.cell_seen_at[(r, c)] = self.step_count
        if not self.cfg.obs_team_sightings:
            return
        for j in range(self.M):
            if not self.prey_alive[j]:
                self.sightings[j] = None
            elif any(self.sees(i, self.prey_pos[j]) for i in range(self.N)):
                self.sightings[j] = (self.prey_pos[j], 0)
            elif self.sightings[j] is not None:
                cell, age = self.sightings[j]
                self.sightings[j] = (cell, age + elapsed)

    def _sighting_features(self, i: int) -> list[float]:
        """Predator i's view of the team's sightings: per prey, nearest first (distance from i's body centre;
        ties and the unknown prey in prey order), [known, row offset / (H-1), column offset / (W-1), age /
        max_steps]; an unknown prey is [0, 0, 0, 1]."""
        r, c = self.predator_pos[i]
        centre = (r + (self.size - 1) / 2, c + (self.size - 1) / 2)
        known, unknown = [], []
        for j in range(self.M):
            if self.sightings[j] is None:
                unknown.append([0.0, 0.0, 0.0, 1.0])
                continue
            (pr, pc), age = self.sightings[j]
            dr, dc = pr - centre[0], pc - centre[1]
            known.append((dr * dr + dc * dc, j, [1.0, dr / (self.H - 1), dc / (self.W - 1), age / self.cfg.max_steps]))
        known.sort(key=lambda entry: entry[:2])
        return [x for _, _, part in known for x in part] + [x for part in unknown for x in part]

    def _coverage_features(self) -> list[float]:
        """The team's coverage map: per block of the grid (row block r * B // H, column block c * B // W, B
        blocks a side), the mean over its cells of min(steps since the team saw the cell, T) / T, T for a cell not
        seen yet."""
        B, T = COVERAGE_BLOCKS, COVERAGE_HORIZON
        totals, counts = [0] * (B * B), [0] * (B * B)
        for r in range(self.H):
            for c in range(self.W):
                block = (r * B // self.H) * B + c * B // self.W
                seen = self.cell_seen_at.get((r, c))
                totals[block] += T if seen is None else min(self.step_count - seen, T)
                counts[block] += 1
        return [total / (count * T) for total, count in zip(totals, counts)]
