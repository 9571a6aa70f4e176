//! Results to the plant's MQTT broker, store-and-forward (issue 14, point 4).
