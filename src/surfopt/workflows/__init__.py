"""What a command does, composed of the layers below: convert, batch, compare, paper."""
