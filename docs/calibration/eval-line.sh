# Sourced by the calibration scripts that read `limbs eval`'s summary line ("... normalised
# MEAN ± STD, mean assembly size SIZE, ..."): the fields they tabulate.
eval_distance() { sed -E 's/.*normalised ([-0-9.]+) ± ([0-9.]+).*/\1,\2/' <<<"$1"; }  # MEAN,STD
eval_assembly_size() { sed -E 's/.*mean assembly size ([0-9.]+).*/\1/' <<<"$1"; }
