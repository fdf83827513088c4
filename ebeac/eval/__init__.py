"""Acting with a trained learner: the policy wrapper, evaluation episodes, the critic check and recordings."""
