"""Using a trained model: Predictor / Forecast (predict), StreamingPredictor, export."""
