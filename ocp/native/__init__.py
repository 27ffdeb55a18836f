"""The toolkit's native side: the one cache root, the C toolchain, BLAS threads, fingerprints."""
