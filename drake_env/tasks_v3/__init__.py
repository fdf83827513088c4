"""The v3 tasks: a v2 task changed where its learnability check (docs/plans/learnability-v1.md) showed it must be."""
