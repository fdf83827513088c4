"""The v4 tasks: a v3 task changed where its learnability check (docs/plans/learnability-v1.md) showed it must be."""
