"""A point robot in the plane and the paper's cross scene (Figure 2): four goals at the ends of a cross."""
