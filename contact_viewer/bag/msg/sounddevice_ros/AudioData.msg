Header header
float32[] data