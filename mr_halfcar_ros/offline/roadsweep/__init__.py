"""`mr-halfcar-sweep --road ...`: every controller over ISO 8608 roads, obstacles or measured
profiles at speeds, scored with the ride metrics of offline/metrics (docs/roads.md)."""
