"""Learning: CDDPG and DDPG on the deviation task, the lean DDPG loss, the shared run skeleton."""
