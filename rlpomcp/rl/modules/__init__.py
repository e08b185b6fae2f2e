"""Custom RLModules on RLlib's new API stack: GNN, LSTM and MLP (``TorchRLModule`` + ``ValueFunctionAPI``)."""

from rlpomcp.rl.modules.gnn import GNNConfig, GNNModule
from rlpomcp.rl.modules.lstm import LSTMConfig, LSTMModule
from rlpomcp.rl.modules.mlp import MLPConfig, MLPModule

__all__ = ["GNNConfig", "GNNModule", "LSTMConfig", "LSTMModule", "MLPConfig", "MLPModule"]
