"""The Franka Research 3 through libfranka's official Python bindings (pylibfranka)."""
