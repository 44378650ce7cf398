pub mod bin;
pub mod mock_http;
pub mod results;
pub mod tmux;
