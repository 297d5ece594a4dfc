"""reflex tooling (the `reflex` command)."""
