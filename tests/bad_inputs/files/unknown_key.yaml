extends: S1
name: unknown_key
colour: red
