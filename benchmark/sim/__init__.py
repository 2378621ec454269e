"""The closed loop: the algorithm interface, the algorithm registry, the per-channel
wrapper and seat allocation of the four-flap seat, the preload warm-up, one closed loop
for any number of flaps, and the plugin contract checker."""
