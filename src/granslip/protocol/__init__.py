"""The experiment: packing preparation, quasistatic compression/decompression, relaxation."""
