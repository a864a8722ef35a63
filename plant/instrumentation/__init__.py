"""What a controller sees and moves: the sensors and their noise, the local PI loops, the operation a
controller returns and the handles it declares."""
