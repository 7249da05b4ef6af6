"""The operator's page: the session in a browser (camera, instruction, status, STOP), and its on-screen pad as
an input device."""
