"""The link layer: the engine process over LCM — the client, the key and the MACs, the
LCM tools and multicast reader, the engine's logs, their export to MCAP and a live
Foxglove bridge, and the machine check (docs/architecture.md "Modules", docs/engine.md).
It imports only the sim, control and model layers and the foundation."""
