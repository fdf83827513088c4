"""Collection: environments, the replay buffer, the behaviour of Eq. 5 and collector processes."""
