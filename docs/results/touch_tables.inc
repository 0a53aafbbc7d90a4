*To be measured:* the touching and clearing sweeps were still running when this page was last built.
