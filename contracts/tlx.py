"""NASA-TLX field names shared by the forms, the store, the exports and the analysis."""
from __future__ import annotations

#: The six subscales in the manual's order (Hart & Staveland 1988).
SCALES: tuple[str, ...] = ("mental", "physical", "temporal", "performance", "effort",
                           "frustration")
#: The weight columns (times each subscale was picked in the 15 pairwise comparisons).
WEIGHTS: tuple[str, ...] = tuple(f"w_{s}" for s in SCALES)
