"""The v2 tasks: a v1 task changed where its learnability check (docs/plans/learnability-v1.md) showed it must be."""
