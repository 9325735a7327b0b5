"""The design layer: variable-structure gains designed and certified by LMIs, the
certified law's workspace bounds, and the certificate checked along the closed loop
(docs/lmi.md, docs/architecture.md "Modules"). cvxpy is imported only when a design runs."""
