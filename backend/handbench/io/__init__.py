"""Readers and writers: files in, typed SI arrays out.  Nothing here computes a result."""
