"""The stage types a sweep runs (`table`) and the Montezuma experiments' stages and commands
(`montezuma`)."""
