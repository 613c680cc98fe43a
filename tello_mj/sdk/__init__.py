"""The Tello SDK side: the SDK 2.0 protocol on the simulated drone (protocol), a UDP server (server),
a client and video reader (client), and `fly --real` (realfly)."""
