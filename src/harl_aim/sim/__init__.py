"""The only code that talks to SUMO: the libsumo/TraCI backend, snapshots, collisions."""
