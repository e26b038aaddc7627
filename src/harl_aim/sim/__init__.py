"""The only code that talks to SUMO: binaries, the libsumo/TraCI backend, snapshots, collisions."""
