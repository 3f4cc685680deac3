"""Theory of the weakly perturbed granular fluid (no simulation imports here)."""
