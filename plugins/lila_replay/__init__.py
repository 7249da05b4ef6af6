"""The replay input: a recorded or hand-written JSON-lines trace played against the loop clock."""
